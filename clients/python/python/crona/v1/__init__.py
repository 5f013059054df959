"""The crona.v1 wire schema, generated from schemas/crona/v1 by clients/python/scripts/gen_proto."""
