"""The Dask tests' cluster: two local worker processes, one thread each (the GL context is per
process), started once per test module and closed after it."""
import pytest


@pytest.fixture(scope="module")
def client():
    from bivar.parallel import close_client, open_client

    client = open_client(workers=2)
    yield client
    close_client(client)
