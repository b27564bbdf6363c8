"""Parts of benchmarks/evaluate_model.py (imported with the benchmarks folder on sys.path)."""
