# Sourced by this folder's scripts: the output folder, Menagerie, and the teacher sets of session 10's candidates.
out=runs/s10
export MENAGERIE_ROOT=/work/shared/menagerie
yaw=$(ls models/teachers/a1-yaw/model_*.pt)
# the other four training robots' teachers, as shipped (session 9)
T4=(--teacher aliengo=models/teachers/aliengo/model_1399.pt --teacher anymal=models/teachers/anymal-robust/model_2921.pt
    --teacher hexapod=models/teachers/hexapod/model_799.pt --teacher octopod=models/teachers/octopod/model_799.pt)
# A1 split by damping: a1-family below 1.0 N m s/rad, a1-yaw above
A1_SPLIT=(--teacher a1=models/teachers/a1-family/model_3108.pt --damped-teacher "a1=$yaw" --damped-above 1.0)
mkdir -p $out/no_teachers  # an empty --teachers folder: only the teachers named on the command line
