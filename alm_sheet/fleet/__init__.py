"""Aggregator scale: a fleet of homes (FLEET.csv), each planned by the one LP of
:mod:`alm_sheet.formulation`, with a fleet peak limit coordinated by hourly prices on the shared cap.

The modules here are plain functions over lists ("chunks") of homes and numpy arrays; only
:mod:`alm_sheet.fleet.engine` imports Dask (the edge that ships chunks to worker processes or a
running cluster). See docs/fleet.md.

- :mod:`.homes`: FLEET.csv reader (a bad row is named by line and reported, others run);
- :mod:`.series`: prices and outdoor temperature per location on the fleet's hour grid;
- :mod:`.simulate`: one home (day-ahead plan or MPC) and the thermostat baseline; a chunk;
- :mod:`.coordinate`: the fleet peak cap by column generation (hourly prices), and the joint LP it equals;
- :mod:`.outputs`: per-home scorecard CSV, aggregate hourly Parquet/CSV, the summary workbook;
- :mod:`.engine`: Dask distributed (LocalCluster or ``--scheduler``), results streamed to disk;
- :mod:`.run`: the ``alm-sheet fleet`` pipeline.
"""
