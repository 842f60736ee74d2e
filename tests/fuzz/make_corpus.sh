#!/usr/bin/env bash
# Seed corpora for the fuzz harnesses: make_corpus.sh OUTDIR
# writes OUTDIR/{obj,ply,rays,scene}/ — small hand-made OBJ and PLY files
# (every face and number form, each PLY encoding, gzip), .rays files of
# ordinary and hostile records (and sizes that are not a multiple of 32),
# and byte strings for the scene decoder.  Deterministic; needs only bash,
# perl and gzip.  Nothing here is committed: the script is.
set -euo pipefail
out=${1:?usage: make_corpus.sh OUTDIR}
mkdir -p "$out"/obj "$out"/ply "$out"/rays "$out"/scene
o=$out/obj p=$out/ply

# ---- OBJ
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n' >"$o/tri.obj"
printf 'v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nf -4 -3 -2\n' >"$o/quad_neg.obj"
printf '# c\r\nv 1e-30 -2.5E+3 .5\r\nvt 0 0\r\nvn 0 0 1\r\nv 0x1p3 inf 1\nv 3 4 5 1 0.5 0.25\nf 1/1/1 2//1 3/1 # x\n' >"$o/forms.obj"
printf 'v 1 2\nf 1 2 3\n' >"$o/bad_short_v.obj"
printf 'v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\nf 1 2 4\nf 1 2\n' >"$o/bad_idx.obj"
printf 'f 1 2 3\nv 0 0 0\nv 1 0 0\nv 0 1 0\n' >"$o/forward.obj"
printf 'v 3.4028235e38 -3.4028236e38 1.17549435e-38\nv 1.40129846e-45 0.1 123456789012345678901234567890\nv 0 0 0\nf 1 2 3\n' >"$o/extreme.obj"
printf 'g grp\nusemtl m\ns off\nl 1 2\no obj\nv 0 0 0\nv 0 0 1\nv 0 1 1\nf 1 2 3\n' >"$o/ignored.obj"
gzip -9nc "$o/quad_neg.obj" >"$o/quad_neg.obj.gz"
head -c 40 "$o/quad_neg.obj.gz" >"$o/truncated.obj.gz"

# ---- PLY
cat >"$p/ascii.ply" <<'PLY'
ply
format ascii 1.0
comment a tetrahedron
element vertex 4
property float x
property float y
property float z
property uchar red
element face 4
property list uchar int vertex_indices
end_header
0 0 0 255
1 0 0 0
0 1 0 0
0 0 1 0
3 0 1 2
3 0 1 3
4 0 2 3 1
3 1 2 3
PLY
cat >"$p/ascii_extra.ply" <<'PLY'
ply
format ascii 1.0
element vertex 3
property double z
property double x
property double y
property list ushort float weights
element edge 1
property int a
property int b
element face 1
property list int uint vertex_index
end_header
0 0 0 2 0.5 0.5
1 0 0 0
0 1 0 1 7
0 1
3 0 1 2
PLY
perl -e '
  sub hdr { my ($fmt) = @_; return "ply\nformat $fmt 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\nelement face 2\nproperty list uchar uint vertex_indices\nend_header\n"; }
  my @v = (0,0,0, 1,0,0, 1,1,0, 0,1,0);
  for my $e (["binary_little_endian","<"],["binary_big_endian",">"]) {
    my ($fmt,$o) = @$e;
    open(my $f, ">", "'"$p"'/$fmt.ply") or die; binmode $f;
    print $f hdr($fmt), pack("f$o*", @v), pack("C", 3), pack("L$o*", 0,1,2), pack("C", 4), pack("L$o*", 0,1,2,3);
    close $f;
  }
  # types: char/short/double positions, int8 counts
  open(my $f, ">", "'"$p"'/types.ply") or die; binmode $f;
  print $f "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty double x\nproperty short y\nproperty char z\nelement face 1\nproperty list char short vertex_indices\nend_header\n";
  print $f pack("d<s<c", 0.5, 1, -1), pack("d<s<c", 2, 0, 0), pack("d<s<c", 0, 3, 1), pack("c", 3), pack("s<*", 0, 1, 2);
  close $f;
  # a header claiming far more data than follows
  open($f, ">", "'"$p"'/huge_count.ply") or die; binmode $f;
  print $f "ply\nformat binary_little_endian 1.0\nelement vertex 4294967295\nproperty float x\nproperty float y\nproperty float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n", pack("f<*", 1,2,3);
  close $f;
'
gzip -9nc "$p/ascii.ply" >"$p/ascii.ply.gz"

# ---- .rays (32-byte records: org, tmin, dir, tmax)
perl -e '
  my $d = "'"$out"'/rays";
  my $inf = 9**9**9; my $nan = -sin($inf);
  sub rec { return pack("f<8", @_); }
  open(my $f, ">", "$d/grid.rays") or die; binmode $f;
  for my $i (0..15) { for my $j (0..15) {
    print $f rec(-2 + $i/4, -2 + $j/4, -5, 0, 0.01*$i, -0.01*$j, 1, $inf); } }
  close $f;
  open($f, ">", "$d/hostile.rays") or die; binmode $f;
  print $f rec(0,0,-5,0, 0,0,1,$inf), rec($nan,0,-5,0, 0,0,1,$inf), rec(0,0,-5,0, 0,0,0,$inf),
           rec(0,0,-5,2, 0,0,1,1), rec(0,0,-5,4,0,0,1,4), rec(0,0,-5,0, 1e-40,0,1e-41,$inf),
           rec(0,0,-5,-$inf, 0,0,1,$inf), rec($inf,0,0,0, 1,0,0,$inf), rec(1,1,1,0, -1,0,0,$inf),
           rec(-1,0,0,0, 0,0,1,$inf), rec(0,0,0,0, 0,0,-0.0,$inf), rec(0.25,0.5,-1e30,0, 0,0,1,$inf),
           rec(2,2,0,0, 0,0,1,$inf), rec(0,0,49,0, 0,0,1e-30,$inf), rec(0,0,0,$nan, 0,1,0,$nan);
  print $f pack("L<8", 0x7f800001, 0xff800000, 1, 0x80000000, 0x00000001, 0x807fffff, 0x3f800000, 0x7f7fffff);
  close $f;
  open($f, ">", "$d/one.rays") or die; binmode $f; print $f rec(0,0,-5,0,0,0,1,$inf); close $f;
  open($f, ">", "$d/short31.rays") or die; binmode $f; print $f substr(rec(0,0,-5,0,0,0,1,$inf), 0, 31); close $f;
  open($f, ">", "$d/long33.rays") or die; binmode $f; print $f rec(0,0,-5,0,0,0,1,$inf), "x"; close $f;
'

# ---- scene decoder inputs (see fuzz_scene.c: leaf byte, counts, flags,
# then floats as selector bytes; grid values are bytes < 192)
perl -e '
  my $d = "'"$out"'/scene";
  srand(12345);
  for my $k (0..23) {
    my $n = 64 + int(rand(1500));
    my $s = "";
    # leaf, nv, nt, ns, nu, flags
    $s .= pack("C6", $k, 3 + int(rand(20)), 1 + int(rand(40)), int(rand(5)), int(rand(3)), $k);
    $s .= pack("C", int(rand(200))) for 1..$n;
    open(my $f, ">", "$d/random$k.bin") or die; binmode $f; print $f $s; close $f;
  }
  # a unit quad on z = 0 (grid byte 32 = 0, 36 = 1) and rays straight down at its diagonal
  my $q = pack("C6", 0, 4, 2, 1, 1, 0);
  $q .= pack("C*", 32,32,32, 36,32,32, 36,36,32, 32,36,32);   # vertices
  $q .= pack("C*", 0,1,2, 0,2,3);                               # triangles
  $q .= pack("C*", 34,34,40, 34);                                # sphere
  $q .= pack("C*", 28,4, 28,4, 44,1);                            # user box
  $q .= pack("C", 8);                                            # rays
  for my $i (0..7) { $q .= pack("C*", 0, 32+$i%5, 32+$i%5, 60, 32, 32, 28); }
  open(my $f, ">", "$d/quad.bin") or die; binmode $f; print $f $q; close $f;
'
echo "corpus in $out: $(find "$out" -type f | wc -l) files"
