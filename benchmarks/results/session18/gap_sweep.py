import sys
from unilegs.training import terrain
from unilegs.training.evaluate import evaluate_policy, load_teacher
ckpt = sys.argv[1]
desc, act, _ = load_teacher(ckpt, sys.argv[2])
for w in [float(x) for x in sys.argv[3].split(",")]:
    terrain.DIFFICULTY["medium"]["gap_width_m"] = w
    r = evaluate_policy(desc, act, terrain="gaps", episodes=4, difficulty="medium")
    print(f"width {w:.2f}: tracking {r['tracking']:.3f} falls {r['fall_rate']:.3f} "
          + " ".join(f"{pc['fall']:.2f}" for pc in r["per_command"]), flush=True)
