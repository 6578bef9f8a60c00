"""Musculoskeletal models in Drake: model files, plants, muscle paths, actuation."""
