# Sourced by this folder's DAgger scripts: session 14's teachers, calibration and collection (session 15's
# common.sh), and R, those teachers with the robust family teacher hexapod-family2 for the hexapod.
source benchmarks/results/session15/common.sh
s19=runs/s19
mkdir -p $s19
R=(--teachers runs/s10/no_teachers --teacher a1=models/teachers/a1-agile/model_1216.pt
   --teacher aliengo=models/teachers/aliengo/model_1399.pt
   --teacher anymal=models/teachers/anymal-robust/model_2921.pt
   --teacher hexapod=models/teachers/hexapod-family2/model_6301.pt
   --teacher octopod=models/teachers/octopod/model_799.pt)
