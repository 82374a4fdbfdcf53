"""Weight-space interpolation of two student checkpoints of one architecture (WiSE-FT / a two-model soup):
    python soup.py A.pt B.pt W OUT.pt      OUT's weights = (1 - W) * A's + W * B's; everything else is B's.
Session 20 interpolated each shipped student (A) with its session-19 r2 refinement (B) at W 0.5."""

import sys

import torch

a, b, w, out = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4]
ca, cb = torch.load(a, weights_only=True), torch.load(b, weights_only=True)
if (ca["student"], ca["hparams"]) != (cb["student"], cb["hparams"]):
    sys.exit(
        f"soup.py: {a} and {b} are different networks "
        f"({ca['student']} {ca['hparams']} / {cb['student']} {cb['hparams']})"
    )
sd = {k: (1 - w) * v + w * cb["state_dict"][k] for k, v in ca["state_dict"].items()}
torch.save({**cb, "state_dict": sd, "init": f"soup of {a} and {b} at {w}"}, out)
print(f"soup.py: wrote {out}")
