"""Schemathesis over the OpenAPI schema of the real server: whatever it sends, never a 5xx."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings

from tests.conftest import ServerProcess


@pytest.fixture(scope="module")
def fuzzed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    srv = ServerProcess(tmp_path_factory.mktemp("fuzz"))
    srv.start()
    yield srv
    srv.stop()


def test_no_server_error_on_any_operation(fuzzed: ServerProcess) -> None:
    # Driven through hypothesis directly: schemathesis' pytest plugin does not load under pytest 9.
    schema = schemathesis.openapi.from_url(fuzzed.base + "/openapi.json")
    operations = [r.ok() for r in schema.get_all_operations()]
    assert {op.path for op in operations} >= {"/api/config", "/api/health"}
    seen: list[str] = []
    for op in operations:
        @settings(max_examples=30, deadline=None, suppress_health_check=list(HealthCheck), database=None)
        @given(op.as_strategy())
        def run(case: schemathesis.Case) -> None:
            response = case.call(timeout=10)
            seen.append(f"{case.method} {case.path} {response.status_code}")
            assert response.status_code < 500, (case.method, case.path, case.body, response.text[:500])
            assert "Traceback" not in response.text

        run()
    assert fuzzed.get("/api/health").status_code in (200, 401)  # and it is still up
    assert len(seen) >= 2 * len(operations)
