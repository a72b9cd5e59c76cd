"""A client generated from pulso's OpenAPI document (openapi-python-client, run by
scripts/contract-check.sh) calls c2d and reads the answer: the document is usable by a
code generator, and what it generates speaks to the server.

    PYTHONPATH=<generated client dir> python scripts/generated_client_check.py BASE_URL
"""

import math
import sys

from pulso_client import Client
from pulso_client.api.analysis import c2d
from pulso_client.models import C2DRequest, C2DResponse


def main() -> None:
    base = sys.argv[1]
    client = Client(base_url=base, raise_on_unexpected_status=True)
    # G(s) = 1/(s+1) with a zero-order hold at T = 0.1 s
    body = C2DRequest.from_dict({"system": {"num": [1], "den": [1, 1]}, "ts": 0.1, "method": "zoh"})
    answer = c2d.sync(client=client, body=body)
    if not isinstance(answer, C2DResponse):
        sys.exit(f"c2d did not answer a C2DResponse: {answer!r}")
    # ZOH of 1/(s+1): (1 - e^-T) / (z - e^-T)
    a = math.exp(-0.1)
    system = answer.system
    num, den = list(system.num), list(system.den)
    close = lambda x, y: math.isclose(x, y, rel_tol=1e-12, abs_tol=1e-15)  # noqa: E731
    ok = (
        answer.method == "zoh"
        and close(system.ts, 0.1)
        and len(num) == 1
        and len(den) == 2
        and close(num[0], 1 - a)
        and close(den[0], 1.0)
        and close(den[1], -a)
    )
    if not ok:
        sys.exit(f"unexpected c2d answer: method {answer.method}, num {num}, den {den}, ts {system.ts}")
    # the bare expression form of a system goes through the generated types too
    again = c2d.sync(client=client, body=C2DRequest.from_dict({"system": "1/(s+1)", "ts": 0.1}))
    if not isinstance(again, C2DResponse) or list(again.system.den) != den:
        sys.exit(f"the expression form answered {again!r}")
    print(f"generated client: c2d answered num {num}, den {den} (1 - e^-0.1, -e^-0.1)")


if __name__ == "__main__":
    main()
