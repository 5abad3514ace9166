"""The benchmark (``hatopt bench``): timings of every solver path against a plain reference."""
