#!/bin/bash
# vs_embree.sh SCENE SET THREADS ROUNDS: best-of-rounds Mrays/s for isect (binary, wide) and embree-peer, interleaved
# Run from a build directory or set BIN to its bin/ (default ./bin).
BIN=${BIN:-./bin}
S=/work/shared/scenes; R=/tmp/rays; sc=$1; set=$2; th=${3:-1}; rounds=${4:-3}
occ=""; [ $set = shadow ] && occ="--occluded"
b=0; w=0; e=0
best() { python3 -c "print(max($1,$2))"; }
for i in $(seq $rounds); do
  x=$(ISECT_KERNEL=binary $BIN/isect trace $S/$sc.obj.gz --rays $R/$sc/$set.rays $occ --threads $th --repeat 5 2>&1 | tail -1 | grep -o 'mrays_per_s=[0-9.]*' | cut -d= -f2); b=$(best $b $x)
  x=$($BIN/isect trace $S/$sc.obj.gz --rays $R/$sc/$set.rays $occ --threads $th --repeat 5 2>&1 | tail -1 | grep -o 'mrays_per_s=[0-9.]*' | cut -d= -f2); w=$(best $w $x)
  x=$(/tmp/peer/embree-peer trace $S/$sc.obj.gz --rays $R/$sc/$set.rays $occ --mode single --threads $th --repeat 5 2>&1 | tail -1 | grep -o 'mrays_per_s=[0-9.]*' | cut -d= -f2); e=$(best $e $x)
done
python3 -c "print(f'$sc $set threads=$th binary={$b:.3f} wide={$w:.3f} embree={$e:.3f} binary/embree={$b/$e:.2f} wide/embree={$w/$e:.2f}')"
