"""
=======================================================
A Sawyer pipeline: from logs to poses the robot replays
=======================================================

The paper's real-world study: novices teach a Sawyer arm to pick a plant from a 10 × 10 tray and
drop it in a bucket, three demonstrations each. Its data were never published;
:func:`~sklearn_tpgmr.datasets.make_horticulture` simulates the study in the Sawyer log format
(time, position, quaternion, hand signal; recordings of different lengths, sampled unevenly).

The path from logs to a replayable trajectory:

1. :class:`~sklearn_tpgmr.adapters.SawyerTrajectoryAdapter` resamples every recording to a fixed
   number of steps and turns it into the paper's state ``[position, rotation vector, hand]``;
2. its ``frames_for`` builds the paper's frames (identity orientation, origins at the plant, the
   bucket and the home position);
3. :class:`~sklearn_tpgmr.compose.TransformedTrajectoryRegressor` chains the adapter and a
   model, so that ``fit`` takes the logs and ``predict`` returns robot poses;
4. the poses are written as CSV files to replay.
"""

# %%
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import LogNorm

from sklearn_tpgmr import TPGMR, AlphaTPGMR
from sklearn_tpgmr.adapters import SawyerTrajectoryAdapter
from sklearn_tpgmr.compose import TransformedTrajectoryRegressor
from sklearn_tpgmr.datasets import make_horticulture

study = make_horticulture(n_participants=1, random_state=0)
recordings = study.recordings[0]  # one participant's three demonstrations
print(study.style[0], [r.shape for r in recordings])
print(study.columns)

# %%
# From recordings to states
# -------------------------
# Positions in centimetres (``position_scale=100``) keep the models' absolute regulariser
# (``reg_covar=1e-4``) small against the spread of the data.
adapter = SawyerTrajectoryAdapter(n_steps=200, position_scale=100.0)
states = adapter.fit_transform(recordings)
print(states.shape, adapter.get_feature_names_out().tolist())

frames = adapter.frames_for(study.targets[0], study.bucket, study.home)
print(frames.shape)  # (n_demos, 3 frames: plant, bucket, home, 8, 8)

# %%
# Fit on the logs, predict poses for every plant of the tray
# ----------------------------------------------------------
# The three demonstrations cover a small part of the tray; the models must reach all 100
# plants. ``predict`` returns poses ``[time, x, y, z, qx, qy, qz, qw, hand]``. With three frames
# in an 8-D state and so few demonstrations, the per-frame fusion order (``fusion="gmr"``, as in
# the authors' code) gives far smoother trajectories here than the joint product; a wider
# smoothing window softens αTP-GMR's hand-over between frames.
tray_frames = adapter.frames_for(study.tray, study.bucket, study.home)
models = {
    "TP-GMR": TransformedTrajectoryRegressor(TPGMR(n_components=5, fusion="gmr"), adapter),
    "αTP-GMR": TransformedTrajectoryRegressor(
        AlphaTPGMR(n_components=5, fusion="gmr", smoothing_window=31), adapter
    ),
}
poses = {}
for name, model in models.items():
    model.fit(recordings, frames)
    poses[name] = model.predict(tray_frames)
print(poses["αTP-GMR"].shape)

# %%
# The grasp error
# ---------------
# As in the paper, a generated trajectory is judged at its critical points: where the hand
# closes (the grab) it should be where the demonstrations grabbed, relative to the plant.
demo_grab = adapter.critical_points(adapter.resample(recordings)).position[:, 1]
grasp_offset = (demo_grab - study.targets[0]).mean(axis=0)
errors = {}
for name, p in poses.items():
    grab = adapter.critical_points(p).position[:, 1]  # (100, 3), metres
    errors[name] = 100 * np.linalg.norm(grab - (study.tray + grasp_offset), axis=1)
    print(f"{name:8s} median grab error {np.nanmedian(errors[name]):5.2f} cm")

norm = LogNorm(0.3, max(np.nanmax(e) for e in errors.values()))
fig, axes = plt.subplots(1, 2, figsize=(10, 5.6), sharex=True, sharey=True, layout="constrained")
for ax, (name, error) in zip(axes, errors.items(), strict=True):
    points = ax.scatter(*study.tray[:, :2].T, c=error, cmap="magma_r", norm=norm, s=90)
    ax.plot(
        *study.targets[0][:, :2].T, "x", color="tab:cyan", ms=12, mew=3, label="demonstrated plants"
    )
    ax.set(title=f"{name}: grab error per plant", xlabel="x (m)", aspect="equal")
axes[0].set_ylabel("y (m)")
# Below the panels, not over the top row of plants.
fig.legend(*axes[0].get_legend_handles_labels(), loc="outside lower center")
fig.colorbar(points, ax=axes, label="grab error (cm)")
plt.show()

# %%
# Seen from the side, for three plants at the far corners of the tray: the demonstrations
# (grey) approach their plants from above, close the hand, lift and move to the bucket.
# αTP-GMR comes down onto each plant (black triangles) from above; between the plant and the
# bucket both models swing wider than anything demonstrated. Far from the demonstrations a
# trajectory can be right where it matters and still unsafe elsewhere: check it against the
# workspace before replaying it.
corners = [0, 9, 90]
fig, axes = plt.subplots(1, 2, figsize=(10, 3.8), sharex=True, sharey=True)
for ax, name in zip(axes, models, strict=True):
    for m, demo in enumerate(states):
        label = "demonstration" if m == 0 else None
        ax.plot(demo[:, 0] / 100, demo[:, 2] / 100, color="0.75", lw=3, label=label)
    for k, plant in enumerate(corners):
        trajectory = poses[name][plant]
        ax.plot(trajectory[:, 1], trajectory[:, 3], lw=1.5, label=f"generated, plant {plant}")
        label = "plant" if k == 0 else None
        ax.plot(*study.tray[plant, [0, 2]], "v", color="k", ms=6, label=label)
    ax.plot(study.bucket[0], study.bucket[2], "s", color="tab:green", ms=8, label="bucket")
    ax.set(title=name, xlabel="x (m)")
axes[0].set_ylabel("z (m)")
axes[1].legend(loc="center left", bbox_to_anchor=(1.02, 0.5), fontsize="small")
fig.tight_layout()
plt.show()

# %%
# Far from the demonstrated plants, TP-GMR's product of the three frames pulls the grasp towards
# the demonstrated region; αTP-GMR gives the plant frame the weight around the grasp, so the hand
# closes where the plant is.
#
# Poses to replay
# ---------------
# ``inverse_transform`` of the adapter turns state trajectories back into poses and, with
# ``path``, writes them as plain CSV files ``time,x,y,z,qx,qy,qz,qw,hand``. The quaternions are
# unit and sign-continuous, ready for the robot's controller. The hand signal is regressed like
# the other state dimensions, so it ramps rather than steps; the grab (dashed line) is where it
# crosses the adapter's ``hand_threshold`` (0.5), which is also how a controller would read it.
model = models["αTP-GMR"]
plant = 57
states_for_plant = model.predict_states(tray_frames[[plant]])
folder = Path(tempfile.mkdtemp())
model.transformer_.inverse_transform(states_for_plant, path=folder)
written = sorted(folder.glob("*.csv"))
print(written[0].name)
print("\n".join(written[0].read_text().splitlines()[:4]))

pose = poses["αTP-GMR"][plant]
grab_step = adapter.critical_points(pose).index[1]
fig, ax = plt.subplots(figsize=(7, 3))
ax.plot(pose[:, 0], 100 * pose[:, 3], color="tab:blue", label="z")
ax.axvline(pose[grab_step, 0], color="0.5", ls="--", lw=1, label="grab (hand crosses 0.5)")
ax.set(xlabel="time (s)", ylabel="z (cm)", title=f"replayable trajectory for plant {plant}")
hand = ax.twinx()
hand.plot(pose[:, 0], pose[:, 8], color="tab:orange", label="hand signal")
hand.set_ylabel("hand signal (0 open, 1 closed)", color="tab:orange")
lines = ax.get_legend_handles_labels()[0] + hand.get_legend_handles_labels()[0]
ax.legend(handles=lines, loc="upper right", fontsize="small")
fig.tight_layout()
plt.show()
