from __future__ import annotations

import pytest
from fastapi.testclient import TestClient
from rpsp_api.main import create_app
from rpsp_services import Settings

#: small caps so every request the tests (and schemathesis) can make stays cheap
TEST_LIMITS = dict(redis_url=None, api_token=None, cors_origins="", max_poses=500, max_trajectory_samples=400,
                   max_t_end=0.5, max_n_h=6, max_n_phi=6, max_population=8, max_iterations=3,
                   max_evaluations=30, max_sweep_designs=6, max_batch_designs=4, max_jobs_per_client=50,
                   processes=1, chunk_size=2, max_body_bytes=200_000,
                   warm_start=False)  # the warm start has its own test (test_warm_start.py)


def make_settings(**over) -> Settings:
    return Settings(**{**TEST_LIMITS, **over})


@pytest.fixture(scope="module")
def app():
    a = create_app(make_settings())
    yield a
    a.state.services.close()


@pytest.fixture(scope="module")
def client(app):
    with TestClient(app) as c:
        yield c
