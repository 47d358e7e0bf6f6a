"""The CLI's jobs as library calls (plan, simulate, export): configs in, results out."""
