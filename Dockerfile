# fleetplan: the REST API (port 8000) and the viser 3D scene (port 8080).
#   docker build -t fleetplan .
#   docker run -e FLEETPLAN_TOKEN="$(python3 -c 'import secrets; print(secrets.token_urlsafe(32))')" \
#              -p 8000:8000 -p 8080:8080 fleetplan
# The server binds 0.0.0.0 inside the container, so it demands a token: without FLEETPLAN_TOKEN it exits at once
# with one line saying so. REST calls send `Authorization: Bearer <token>`; open the scene at
# http://<host>:8080/?token=<token>. It runs as the unprivileged user `fleetplan`.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 \
    NUMBA_CACHE_DIR=/opt/fleetplan/.numba-cache \
    FLEETPLAN_DB_PATH=/opt/fleetplan/var/fleetplan.sqlite3
WORKDIR /opt/fleetplan

RUN useradd --system --uid 10001 --home-dir /opt/fleetplan --shell /usr/sbin/nologin fleetplan

COPY pyproject.toml README.md ./
COPY planner ./planner
COPY app ./app
COPY static_maps ./static_maps
# Editable install: the shipped static_maps/ are found next to the package. Code stays root-owned (read-only
# for the service); only the numba cache and the scenario database are the service's.
RUN pip install -e . \
    && mkdir -p "$NUMBA_CACHE_DIR" var \
    && chown fleetplan:fleetplan "$NUMBA_CACHE_DIR" var

USER fleetplan
# Compile every planner kernel now (numba's cache, as the user that runs them), so no worker compiles at start.
RUN python -c "from planner.warmup import warm_up; warm_up()"

EXPOSE 8000 8080
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s \
    CMD python -c "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=4)"
CMD ["fleetplan", "serve", "--host", "0.0.0.0", "--port", "8000", "--viz-port", "8080"]
