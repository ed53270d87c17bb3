# fleetplan: the REST API (port 8000) and the viser 3D scene (port 8080).
#   docker build -t fleetplan . && docker run -p 8000:8000 -p 8080:8080 fleetplan
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1
WORKDIR /opt/fleetplan

COPY pyproject.toml README.md ./
COPY planner ./planner
COPY app ./app
COPY static_maps ./static_maps
# Editable install: the shipped static_maps/ are found next to the package.
RUN pip install -e . \
    && python -c "import planner; planner.solve(planner.load_scenario('static_maps/arena.json'), method='independent')"

EXPOSE 8000 8080
CMD ["fleetplan", "serve", "--host", "0.0.0.0", "--port", "8000", "--viz-port", "8080"]
