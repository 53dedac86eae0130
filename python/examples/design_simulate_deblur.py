# %% [markdown]
# # A focus-sweep camera from design to deblurred image
#
# Notebook-style (cells marked `# %%`, runs in Jupyter, VS Code or as a
# script): check the paper's telecentric camera with `ipsf.design`, simulate a
# capture of a moving scene with `ipsf.simulate`, deblur it with one kernel,
# score it against the ground truth and plot the result with matplotlib.
#
#     python python/examples/design_simulate_deblur.py [--out FIGURE.png]

# %%
import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # write a file; drop this line in a notebook
import matplotlib.pyplot as plt
import numpy as np

import ipsf

ROOT = Path(__file__).resolve().parents[2]
ap = argparse.ArgumentParser()
ap.add_argument("--out", type=Path, default=Path("design_simulate_deblur.png"))
ap.add_argument("--size", type=int, default=256, help="frame side in px")
args, _ = ap.parse_known_args()

# %% [markdown]
# ## 1. Design: how fast may objects move?

# %%
camera = ROOT / "examples" / "cameras" / "paper_telecentric.toml"
d = ipsf.design(camera, max_speed_px_per_s=30.0)
print(f"blur growth s_b = {d['s_b_px_per_s']:.2f} px/s, R = {d['radius_px']:.2f} px")
print(f"objects up to {d['max_object_speed_px_per_s']:.1f} px/s keep mu <= 1")

# %% [markdown]
# ## 2. Simulate a capture of moving objects

# %%
scene = ROOT / "examples" / "moving_objects_sweep.toml"
cap = ipsf.simulate(scene, size=args.size)
observed, sharp, kernel = cap["observed"], cap["sharp"], cap["kernel"]
print(f"capture {observed.shape}, kernel {kernel.shape}, mu_max = {cap['meta']['mu_max']:.2f}")

# %% [markdown]
# ## 3. Deblur with the one static IPSF, and score it

# %%
wiener = ipsf.deblur(observed, kernel, nsr=1e-3)
default = ipsf.deblur(observed, kernel)  # noise estimated, sparse-gradient prior
for name, img in [("observed", observed), ("Wiener", wiener), ("default", default)]:
    print(f"{name:>9}: PSNR {ipsf.psnr(sharp, img):.2f} dB, SSIM {ipsf.ssim(sharp, img):.3f}")

# %%
fig, ax = plt.subplots(1, 5, figsize=(16, 3.6))
for a, (title, img) in zip(ax, [("sharp", sharp), ("observed", observed),
                                 ("Wiener", wiener), ("default", default)]):
    a.imshow(np.clip(img, 0, 1), cmap="gray", vmin=0, vmax=1)
    a.set_title(title)
    a.axis("off")
im = ax[4].imshow(cap["mu_map"], cmap="viridis")
ax[4].set_title("mu over the frame")
ax[4].axis("off")
fig.colorbar(im, ax=ax[4], fraction=0.046)
fig.tight_layout()
fig.savefig(args.out, dpi=100)
print(f"wrote {args.out}")
