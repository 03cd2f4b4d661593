"""Pipeline: the product graph, processing of a run, batches and executors."""
