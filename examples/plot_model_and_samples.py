"""
==================================================
Looking inside a model: ellipses, weights, samples
==================================================

Three views of a fitted αTP-GMR:

* :func:`~sklearn_tpgmr.plotting.plot_model` draws each component's covariance ellipse
  (2 σ) in the coordinates of every frame and, for one situation's frames, the components seen
  from each frame, their product (weighted by the frame weights at the component's time) and
  the reproduction with its ±2 σ tube;
* :func:`~sklearn_tpgmr.plotting.plot_frame_weights` draws the relevance weights α over time;
* ``sample(frames, n_samples)`` draws trajectories whose mean and covariance at every step are
  those of ``predict(frames, return_cov=True)``, correlated over time by a squared-exponential
  kernel whose length scale is the components' typical time spread (GMR itself says nothing
  about how the steps co-vary): the variability the model learned, as trajectories.
"""

# %%
import matplotlib.pyplot as plt

from sklearn_tpgmr import AlphaTPGMR
from sklearn_tpgmr.datasets import make_reaching
from sklearn_tpgmr.plotting import plot_frame_weights, plot_model

data = make_reaching(random_state=0)
model = AlphaTPGMR(n_components=3).fit(data.X, data.frames)
print(f"gamma_ = {model.gamma_:.3g}")

# %%
# The components in every frame, and the fused model for the second demonstration's frames
# -----------------------------------------------------------------------------------------
# (the time stamps run from 0 to 1; the reaching data are in metres)
plot_model(model, data.frames[1], time_unit="normalised", fig=plt.figure())
plt.show()

# %%
# The frame weights
# -----------------
plot_frame_weights(
    model, time_unit="normalised", ax=plt.figure(figsize=(7, 3.5), layout="constrained").gca()
)
plt.show()

# %%
# Samples for a new situation
# ---------------------------
# The goal frame moved by 0.5 m; twenty trajectories from the model's distribution.
new = data.frames[:1].copy()
new[0, 1, :2, 2] += [0.5, -0.3]
samples = model.sample(new, n_samples=20, random_state=0)
mean = model.predict(new)[0]
fig, ax = plt.subplots(figsize=(5.5, 5))
for k, trajectory in enumerate(samples[0]):
    label = "sample" if k == 0 else None
    ax.plot(*trajectory.T, color="tab:gray", lw=0.7, alpha=0.7, label=label)
ax.plot(*mean.T, color="tab:orange", lw=2, label="predict (mean)")
ax.plot(*new[0, :, :2, 2].T, "s", color="k", ms=5, label="frame origins")
ax.set_xlabel("x1 (m)")
ax.set_ylabel("x2 (m)")
ax.set_aspect("equal", adjustable="datalim")
ax.legend()
plt.show()
