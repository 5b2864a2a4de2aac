"""studies: declarative parameter studies (TOML specs) and the resumable joblib/Dask runner."""
