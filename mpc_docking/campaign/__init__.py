"""Monte Carlo campaigns: seeded dispersions, Dask execution, Parquet results, resume, and
the dockability envelope (``mpc-docking campaign``).

* :mod:`~mpc_docking.campaign.dispersions`: run ``i``'s dispersed truth from ``(seed, i)``;
* :mod:`~mpc_docking.campaign.runner`: one run, a chunk per Dask task, the orchestration;
* :mod:`~mpc_docking.campaign.results`: the Parquet dataset, resume check, summary;
* :mod:`~mpc_docking.campaign.envelope`: grid mode and the physical dockability bound.
"""
