"""
=====================================================
From raw robot logs to replay files, in two commands
=====================================================

What a lab has after a demonstration session on a Sawyer: one ``rostopic echo -p`` log of the
end-effector state per demonstration, a gripper log that publishes ``True`` / ``False`` only
when the command changes, and where the objects were. This example writes such logs, then

1. ``python -m sklearn_tpgmr fit`` turns them into a model file,
2. ``python -m sklearn_tpgmr predict`` turns the model and new object poses into replay CSVs and
   a preview,

and does the same through the Python API, to the same numbers.
"""

# %%
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from sklearn_tpgmr import AlphaTPGMR
from sklearn_tpgmr.__main__ import main
from sklearn_tpgmr.adapters import SawyerTrajectoryAdapter, read_recording
from sklearn_tpgmr.compose import TransformedTrajectoryRegressor
from sklearn_tpgmr.datasets import make_horticulture

work = Path(tempfile.mkdtemp())
study = make_horticulture(n_participants=1, random_state=0)

# %%
# Raw logs, as the robot wrote them
# ---------------------------------
# Time stamps in nanoseconds since 1970 under ``%time``; the second demonstration starts with a
# two-second wait before the arm moves. The gripper log holds only the changes: close, open.
POSE = [f"field.pose.position.{a}" for a in "xyz"]
POSE += [f"field.pose.orientation.{a}" for a in "xyzw"]
logs = work / "logs"
logs.mkdir()
for k, rec in enumerate(study.recordings[0]):
    if k == 1:  # a 2 s wait at the home pose before moving
        dt = np.median(np.diff(rec[:, 0]))
        wait = np.repeat(rec[:1], int(2.0 / dt), axis=0)
        wait[:, 0] = np.arange(len(wait)) * dt
        rec = np.vstack([wait, rec + np.r_[len(wait) * dt, np.zeros(8)]])
    stamps = 1_700_000_000_000_000_000 + np.round(rec[:, 0] * 1e9).astype(np.int64)
    rows = [",".join(["%time", *POSE])]
    rows += [
        f"{s}," + ",".join(f"{v:.6f}" for v in row[1:8]) for s, row in zip(stamps, rec, strict=True)
    ]
    (logs / f"demo{k}.csv").write_text("\n".join(rows) + "\n")
    changes = np.flatnonzero(np.diff(rec[:, 8]) != 0) + 1
    gripper = [f"{stamps[j]},{'True' if rec[j, 8] else 'False'}" for j in changes]
    (logs / f"demo{k}.hand.csv").write_text("%time,field.data\n" + "\n".join(gripper) + "\n")
print(sorted(p.name for p in logs.iterdir()))
print((logs / "demo0.hand.csv").read_text())


def write_objects(path, names, plants):
    """One row per recording (or situation) and object: the plant, the bucket, home."""
    rows = ["recording,object,x,y,z,qx,qy,qz,qw"]
    for name, plant in zip(names, plants, strict=True):
        for obj, p in (("plant", plant), ("bucket", study.bucket), ("home", study.home)):
            rows.append(f"{name},{obj}," + ",".join(repr(float(v)) for v in p) + ",0,0,0,1")
    path.write_text("\n".join(rows) + "\n")


write_objects(work / "objects.csv", ["demo0", "demo1", "demo2"], study.targets[0])
print("\n".join((work / "objects.csv").read_text().splitlines()[:4]))

# %%
# Two commands
# ------------
# ``main([...])`` is what ``python -m sklearn_tpgmr ...`` runs; the arguments are the command
# line's. ``--trim`` cuts the wait; states in centimetres (``--units cm``).
fit = f"fit {logs} --objects {work / 'objects.csv'} --out {work / 'model.skops'} "
fit += "--method alpha --n-components 5 --n-steps 100 --units cm --trim --loo"
print("python -m sklearn_tpgmr", fit)
assert main(fit.split()) == 0

new_plants = study.tray[[22, 47, 77]]
write_objects(work / "new.csv", ["plant22", "plant47", "plant77"], new_plants)
predict = f"predict {work / 'model.skops'} --objects {work / 'new.csv'} --out {work / 'replay'} "
predict += "--start 0.45,0.2,0.3"
print("python -m sklearn_tpgmr", predict)
assert main(predict.split()) == 0
print("\n".join((work / "replay" / "plant47.csv").read_text().splitlines()[:3]))

# %%
# The preview ``predict`` wrote: the three trajectories from above and from the side, with the
# objects' positions.
fig, ax = plt.subplots(figsize=(9, 3.8))
ax.imshow(plt.imread(work / "replay" / "preview.png"))
ax.set_axis_off()  # an image of a figure: its own axes carry the labels
plt.show()

# %%
# The same through the Python API
# -------------------------------
# The adapter reads the pairs ``(endpoint log, gripper log)``; ``frames_from_pose`` puts the
# frames in the states' unit (the positions times ``position_scale``) and takes the objects'
# orientations. ``hand_output="threshold"`` makes the hand column the 0 / 1 command, and
# ``start`` blends the beginning of each trajectory onto the robot's current pose.
adapter = SawyerTrajectoryAdapter(
    n_steps=100, position_scale=100.0, trim=True, hand_output="threshold"
)
recordings = [(logs / f"demo{k}.csv", logs / f"demo{k}.hand.csv") for k in range(3)]


def frames_of(plants):
    fixed = [np.broadcast_to(p, plants.shape) for p in (study.bucket, study.home)]
    positions = np.stack([plants, *fixed], axis=1)  # (n, 3 objects, 3)
    identity = np.broadcast_to([0.0, 0.0, 0.0, 1.0], positions.shape[:2] + (4,))
    return adapter.frames_from_pose(positions, identity)


model = TransformedTrajectoryRegressor(AlphaTPGMR(n_components=5, fusion="gmr"), adapter)
model.fit(recordings, frames_of(study.targets[0]))
poses = model.transformer_.inverse_transform(
    model.predict_states(frames_of(new_plants)), start=[0.45, 0.2, 0.3]
)
from_cli = read_recording(work / "replay" / "plant47.csv")
print(f"largest difference to the command line's replay: {np.abs(poses[1] - from_cli).max():.1e}")

# %%
# Seen from the side: each trajectory starts at the current pose, comes down onto its plant
# (triangles), closes the hand (dots: where the command turns to 1), lifts and drops the plant
# in the bucket (square).
fig, ax = plt.subplots(figsize=(7, 3.6))
for pose, plant in zip(poses, new_plants, strict=True):
    (line,) = ax.plot(pose[:, 1], pose[:, 3], lw=1.5)
    grab = np.argmax(pose[:, 8] > 0.5)
    ax.plot(pose[grab, 1], pose[grab, 3], "o", color=line.get_color())
    ax.plot(plant[0], plant[2], "v", color=line.get_color(), ms=8)
ax.plot(study.bucket[0], study.bucket[2], "s", color="k", ms=8, label="bucket")
ax.plot([], [], "v", color="0.4", label="plant")
ax.plot([], [], "o", color="0.4", label="hand closes")
ax.set(xlabel="x (m)", ylabel="z (m)", title="replay trajectories, side view")
ax.legend(loc="upper right", fontsize="small")
fig.tight_layout()
plt.show()

# %%
# To run on the robot, each replay CSV's poses become Cartesian waypoints of Intera's motion
# interface and its hand column gripper commands (see the user guide's "Replaying on a Sawyer").
