# stria_pipeline: see the module headers
