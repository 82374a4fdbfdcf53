# Sourced by this folder's DAgger scripts: session 14's five teachers and calibration, its collection, and
# ensure_collection, which makes that collection as session 14 made it when it is missing.
source benchmarks/results/session10_yaw/teachers.sh
out=runs/s15
mkdir -p $out
T=(--teachers runs/s10/no_teachers --teacher a1=models/teachers/a1-agile/model_1216.pt "${T4[@]}")
cal=(--calibrate-commands nominal --calibrate-commands a1=command)
data=runs/s14/data_cal_a1cmd  # bash benchmarks/results/session14/dagger_calibrated.sh ... a1cmd made it first
ensure_collection() {
  if [ ! -f $data/octopod.npz ]; then
    unilegs-train collect --preset cpu --out $data "${T[@]}" "${cal[@]}" > $out/collect.log 2>&1
  fi
}
