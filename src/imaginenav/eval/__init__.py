"""Evaluation at scale: parallel, resumable episode runs, aggregation with intervals, reports.

- :mod:`imaginenav.eval.runner`: :class:`~imaginenav.eval.runner.EpisodeJob`,
  :func:`~imaginenav.eval.runner.derive_episode_seed`, :func:`~imaginenav.eval.runner.run_jobs`
  (in-process, spawn process pool or Ray; one JSONL line per finished episode; a killed run resumes
  where it stopped; failed episodes are recorded with ``status="error"`` and retried next time).
- :mod:`imaginenav.eval.aggregate`: SR / SPL / SoftSPL / DTG / steps per method or per category,
  each with a percentile-bootstrap 95% interval; markdown and CSV tables.
- :mod:`imaginenav.eval.report`: one self-contained HTML page with tables, plots and trajectories.
- :mod:`imaginenav.eval.runinfo`: ``run.json`` (config, seeds, git revision, checkpoint hashes).

Example::

    from imaginenav.eval.runner import build_jobs, run_jobs, load_results
    from imaginenav.eval.aggregate import aggregate, to_markdown
    from imaginenav.eval.report import write_report
    from imaginenav.eval.runinfo import write_run_record

    jobs = build_jobs({"imaginenav": cfg}, episode_ids, split="val", run_seed=0)
    write_run_record("runs/val", cfg, {"run_seed": 0}, {"where2imagine": "w2i.safetensors"})
    run_jobs(jobs, "imaginenav.eval.episode:run_episode", "runs/val/results.jsonl", workers=2)
    results = load_results("runs/val/results.jsonl")
    print(to_markdown(aggregate(results)))
    write_report("runs/val", results, title="ImagineNav, val")

Nothing here imports the agent, a simulator or a GL context: the episode function does, in each worker.
"""
