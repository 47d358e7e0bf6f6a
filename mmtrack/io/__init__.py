"""File formats shared by the stages: mmtrack's HDF5 schema and atomic writes."""
