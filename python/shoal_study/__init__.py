"""shoal studies: Monte-Carlo runs and parameter sweeps of shoal's scenarios on Dask distributed.

`python -m shoal_study STUDY.toml --out DIR` derives one scenario per point of the study's axes,
runs `shoal simulate` for each (on a LocalCluster by default, or `--scheduler tcp://HOST:PORT`),
and writes `DIR/study.csv`, `DIR/summary.json` and plots. See docs/studies.md.
"""
