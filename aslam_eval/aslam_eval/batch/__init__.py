"""Headless lockstep explorations: the nodes' core code on one sim clock, no DDS.

Public API: ``run_job(job) -> report dict`` (see batch.run for the job keys).
"""

from .run import JOB_KEYS, check_job, run_job

__all__ = ['JOB_KEYS', 'check_job', 'run_job']
