# Sourced by this folder's scripts: the output folder, Menagerie, and the teacher sets of session 10's candidates.
out=runs/s10
export MENAGERIE_ROOT=${MENAGERIE_ROOT:-/work/shared/menagerie}
yaw=$(ls models/teachers/a1-yaw/model_*.pt)
# the other four training robots' teachers, as shipped (session 9)
T4=(--teacher aliengo=models/teachers/aliengo/model_1399.pt --teacher anymal=models/teachers/anymal-robust/model_2921.pt
    --teacher hexapod=models/teachers/hexapod/model_799.pt --teacher octopod=models/teachers/octopod/model_799.pt)
# A1 split by damping: a1-family below 1.0 N m s/rad, a1-yaw above
A1_SPLIT=(--teacher a1=models/teachers/a1-family/model_3108.pt --damped-teacher "a1=$yaw" --damped-above 1.0)
mkdir -p $out/no_teachers  # an empty --teachers folder: only the teachers named on the command line
# Table III beside the shipped table's normalisers (A1 by a1-agile, Go2 by go2-robust), flat or medium mixed, with the
# held-out variants and Menagerie's Go2:  table3 TERRAIN OUT_PREFIX STUDENT.pt ...  (-> OUT_PREFIX.{md,json,png,log});
# EPISODES per command, default 2 (session 12: 8)
table3() {
  local terrain=$1 prefix=$2
  shift 2
  unilegs-eval student --students "$@" --teachers runs/s10/no_teachers \
    --teacher a1=models/teachers/a1-agile/model_1216.pt "${T4[@]}" --teacher go2=models/teachers/go2-robust/model_2308.pt \
    --terrain "$terrain" --difficulty medium --episodes "${EPISODES:-2}" --held-out --model menagerie --out "$prefix" \
    > "$prefix.log" 2>&1
}
# One DAgger round (3 epochs, 256 envs) from INIT on DATA, then the Go2 rollouts (session 9's go2_rollouts.sh):
#   dagger_round KIND DATA INIT SEED STUDENT.pt ONNX ROLLOUT_PREFIX TEACHER_ARGS...   (log: STUDENT.log)
dagger_round() {
  local kind=$1 data=$2 init=$3 seed=$4 pt=$5 onnx=$6 prefix=$7 log=$(dirname "$5")/steps.log
  shift 7
  echo "== $(date -u +%T) dagger ($(basename "$pt" .pt))" | tee -a "$log"
  unilegs-train student --kind "$kind" --data "$data" --init "$init" --dagger --dagger-rounds 1 --dagger-epochs 3 \
    --dagger-envs 256 --seed "$seed" "$@" --out "$pt" > "${pt%.pt}.log" 2>&1
  echo "== $(date -u +%T) rollouts ($(basename "$pt" .pt))" | tee -a "$log"
  bash benchmarks/results/session9_agile/go2_rollouts.sh "$pt" "$onnx" "$prefix"
  echo "== $(date -u +%T) done ($(basename "$pt" .pt))" | tee -a "$log"
}
