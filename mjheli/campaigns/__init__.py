"""Layer 7, campaigns: thousands of flights over an envelope, here or on Dask, their Parquet file,
summary and figures. Imports every layer below.
"""
