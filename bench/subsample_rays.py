#!/usr/bin/env python3
"""subsample_rays.py IN.rays OUT.rays [N]: at most N (default 50 000) rays
taken evenly spaced through a .rays file (32-byte records), for the callgrind
scripts (sim_cycles.sh, kernel_profile.sh), which would take hours on a
million rays."""
import sys

data = open(sys.argv[1], 'rb').read()
limit = int(sys.argv[3]) if len(sys.argv) > 3 else 50000
n = len(data) // 32
step = max(1, n // limit)
open(sys.argv[2], 'wb').write(b''.join(data[i * 32:(i + 1) * 32] for i in range(0, n, step))[:limit * 32])
