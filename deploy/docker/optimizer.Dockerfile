# The graspbo optimiser image (also runs the router): graspbo-common and graspbo-optimizer with
# their dependencies (SciPy, rerun-sdk), and the `graspbo` command. The worker package is
# installed without its dependencies (no PyBullet, trimesh, matplotlib): the command only
# reads its option definitions. Build from the repository root:
#   docker build -f deploy/docker/optimizer.Dockerfile -t graspbo-optimizer .
FROM python:3.11-slim

ENV PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1 PYTHONUNBUFFERED=1 \
    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1

WORKDIR /src
COPY common ./common
COPY services/optimizer ./services/optimizer
RUN pip install ./common ./services/optimizer
COPY services/worker ./services/worker
COPY pyproject.toml README.md ./
COPY src ./src
RUN pip install --no-deps ./services/worker .

COPY deploy/etc/graspbo/router.json5 /etc/graspbo/router.json5
COPY deploy/etc/graspbo/optimizer.json5 /etc/graspbo/optimizer.json5
RUN useradd --system --no-create-home graspbo && mkdir /runs && chown graspbo /runs
USER graspbo
WORKDIR /runs

ENTRYPOINT ["graspbo"]
CMD ["router", "--zenoh-config", "/etc/graspbo/router.json5", "--listen", "tcp/0.0.0.0:7447"]
