"""Reports: figures and summaries, one shared style."""
