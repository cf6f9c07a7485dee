"""graspscan's files: the grasp Parquet (schema, writer, metadata), the contacts
beside it, the output lock and path safety."""
