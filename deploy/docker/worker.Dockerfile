# The graspbo worker image: graspbo-common and graspbo-worker with their dependencies
# (PyBullet, trimesh, SciPy) and nothing of the optimiser. Build from the repository root:
#   docker build -f deploy/docker/worker.Dockerfile -t graspbo-worker .
# PyBullet 3.2.7 ships a Linux wheel for CPython 3.11 only: keep the base at 3.11.
FROM python:3.11-slim

ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1 PYTHONUNBUFFERED=1 \
    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 GRASPBO_ASSETS=/opt/graspbo/assets

WORKDIR /src
COPY common ./common
COPY services/worker ./services/worker
RUN pip install ./common ./services/worker

COPY assets /opt/graspbo/assets
COPY deploy/etc/graspbo/worker.json5 /etc/graspbo/worker.json5
RUN useradd --system --no-create-home graspbo
USER graspbo
WORKDIR /tmp

# `python -m graspbo_worker.service` takes the options of `graspbo worker`.
ENTRYPOINT ["python", "-m", "graspbo_worker.service", "--zenoh-config", "/etc/graspbo/worker.json5"]
CMD ["--connect", "tcp/router:7447"]
