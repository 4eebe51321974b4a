"""Test support, not the product: the numpy reference implementation (:mod:`.reference`),
the oracle that the tests and benchmarks compare the library against."""
