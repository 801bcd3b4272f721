# ---
# jupyter:
#   jupytext:
#     formats: py:percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # ddmr_mj quickstart
#
# One perturbed HBE-RoboCar driven once round the figure-eight by the adaptive LQR, fed
# back from the EKF on noisy sensors; then a batch of robots, each the single run of its
# own seed. Open it as a notebook with `jupytext --to notebook examples/quickstart.py`
# (`pip install jupytext`), or run it as a script.

# %%
import ddmr_mj as dm

res = dm.run("eight", estimator="ekf", perturb=True, seed=3)
m = res.metrics
print(f"tracking RMS {100 * m['rms_position_error_m']:.2f} cm (true against desired), "
      f"estimation RMS {100 * m['rms_estimation_error_m']:.2f} cm (estimate against true)")
print("overconfident:", bool(m["overconfident"]))

# %% [markdown]
# The desired, true and estimated paths, and the errors against time:

# %%
fig = res.plot()

# %% [markdown]
# The trace holds every recorded array, leading axis the robots (one here):

# %%
tr = res.trace
print(tr.true_pose.shape, tr.est_pose.shape, tr.p_pose.shape)

# %% [markdown]
# Four robots at once, on the flower, each its own seed's single run:

# %%
batch = dm.run_batch("flower", seeds=range(4), perturb=True)
for seed, rms in zip(batch.seeds, batch.metrics["rms_position_error_m"], strict=True):
    print(f"seed {seed}: tracking RMS {100 * rms:.2f} cm")

# %% [markdown]
# The samples as a table (`pip install 'ddmr_mj[dataframe]'`):

# %%
df = batch.trace.to_dataframe()
df.groupby("robot")[["belief", "nis_gyro", "nis_accel"]].mean()
