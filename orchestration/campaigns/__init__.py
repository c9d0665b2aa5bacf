"""Monte-Carlo robustness campaigns (docs/campaigns.md): a TOML spec of varied parameters,
runs on Dask workers that reuse their FMU instances, results appended to parquet as they
finish, and a report regenerated from those files alone."""
