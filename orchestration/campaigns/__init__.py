"""Monte-Carlo robustness campaigns (docs/campaigns.md): a TOML spec of varied parameters,
runs on Dask workers that reuse their FMU instances, results appended to parquet as they
finish, and a report regenerated from those files alone; requirements in STL checked on every
run, Sobol' indices on Saltelli's design, and the falsifier that searches a spec's box for the
worst case of a requirement on the same workers."""
