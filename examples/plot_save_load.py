"""
===================================
Saving and loading a model safely
===================================

A model is fitted once, on a workstation, and used on the computer that drives the robot. The
fitted estimators hold only NumPy arrays and plain Python values, so any of scikit-learn's
persistence routes works; the question is which one is *safe* for a file that has travelled.

* `skops <https://skops.readthedocs.io>`__ (``skops.io``) stores the model in a format that is
  not executed when loaded: it rebuilds only the types you say you trust and refuses the rest.
  :mod:`sklearn_tpgmr.persistence` wraps it: :func:`~sklearn_tpgmr.persistence.dump`, and
  :func:`~sklearn_tpgmr.persistence.load`, which trusts exactly the package's own types
  (:func:`~sklearn_tpgmr.persistence.trusted_types`). Use it for every file you did not write
  yourself.
* ``pickle`` and ``joblib`` run whatever code the file asks for while loading it. Use them only
  for files you wrote, and check a hash before loading.
"""

# %%
import hashlib
import os
import tempfile
from pathlib import Path

import joblib
import matplotlib.pyplot as plt
import numpy as np
import skops.io as sio

from sklearn_tpgmr import AlphaTPGMR
from sklearn_tpgmr.datasets import make_reaching
from sklearn_tpgmr.persistence import dump, load, trusted_types

data = make_reaching(random_state=0)
model = AlphaTPGMR(n_components=3, gamma="auto").fit(data.X, data.frames)
folder = Path(tempfile.mkdtemp())

# %%
# skops: trust only what you expect
# ---------------------------------
# ``skops.io.get_untrusted_types`` lists the types a file would build that skops does not trust
# by default. For a model written by this package, that is the package's estimator class and
# nothing else. :func:`~sklearn_tpgmr.persistence.load` passes skops an explicit allow-list, the
# package's types, so there is nothing to decide by hand for the package's own models.
path = folder / "reaching.skops"
dump(model, path)
print(sio.get_untrusted_types(file=path))
print(set(sio.get_untrusted_types(file=path)) <= set(trusted_types()))

loaded = load(path)
same = np.array_equal(loaded.predict(data.frames), model.predict(data.frames))
print(f"identical reproductions after loading: {same}")

# %%
# A file that asks for more is refused. Here a model is given a reference to ``os.system``
# before being saved — as a tampered file would. Loading it raises before anything from the file
# is run; the message names the type that was not trusted.
tampered = AlphaTPGMR(n_components=3, gamma=-1.0).fit(data.X, data.frames)
tampered.on_load = os.system
dump(tampered, folder / "tampered.skops")
print(sio.get_untrusted_types(file=folder / "tampered.skops"))
try:
    load(folder / "tampered.skops")
except sio.exceptions.UntrustedTypesFoundException as error:
    print(f"refused: {error}")

# %%
# pickle and joblib: only for your own files
# -------------------------------------------
# Loading a pickle can run arbitrary code, so a pickled model must come from a place you
# control. Recording a SHA-256 hash when writing and checking it before loading catches a file
# that was replaced or altered on the way.
path = folder / "reaching.joblib"
joblib.dump(model, path)
recorded = hashlib.sha256(path.read_bytes()).hexdigest()  # keep this beside the deployment

if hashlib.sha256(path.read_bytes()).hexdigest() != recorded:
    raise RuntimeError(f"{path} has changed since it was written: do not load it.")
from_joblib = joblib.load(path)
print(np.array_equal(from_joblib.predict(data.frames), model.predict(data.frames)))

# %%
# The loaded model on the robot's side
# ------------------------------------
# The loaded model needs no training data: new frames in, trajectories out, here with the
# covariance of every generated point, which says where the model is unsure.
new_frames = data.frames[:1].copy()
new_frames[0, 0, :2, 2] += [1.0, 0.5]
trajectory, cov = loaded.predict(new_frames, return_cov=True)
spread = np.sqrt(np.trace(cov[0], axis1=-2, axis2=-1))

fig, ax = plt.subplots(figsize=(6, 4.5))
for x in data.X:
    ax.plot(*x.T, color="0.8", lw=3)
points = ax.scatter(*trajectory[0].T, c=spread, s=8, cmap="plasma", zorder=3)
ax.plot(*new_frames[0, 0, :2, 2], "o", color="tab:red", label="new start frame", zorder=4)
ax.plot(*new_frames[0, 1, :2, 2], "s", color="k", label="goal frame", zorder=4)
fig.colorbar(points, label="√trace of the point's covariance")
ax.set(aspect="equal", title="reproduction by the loaded model", xlabel="x (m)", ylabel="y (m)")
ax.legend(loc="upper left")
fig.tight_layout()
plt.show()
