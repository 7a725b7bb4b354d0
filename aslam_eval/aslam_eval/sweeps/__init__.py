"""The sweep's parts: job expansion, the process pool, the Ray backend, results, summary."""
