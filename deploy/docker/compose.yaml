# graspbo on one Docker host: the router, N workers and one optimisation run.
#   docker compose -f deploy/docker/compose.yaml up --build --scale worker=8
# Workers on other machines join the same router (port 7447 is published):
#   docker run --rm graspbo-worker --connect tcp/<this host>:7447
# The run's journal, summary and recording land in the volume graspbo_runs:
#   docker compose -f deploy/docker/compose.yaml cp optimizer:/runs ./runs
name: graspbo

services:
  router:
    image: graspbo-optimizer
    build:
      context: ../..
      dockerfile: deploy/docker/optimizer.Dockerfile
    command: ["router", "--zenoh-config", "/etc/graspbo/router.json5", "--listen", "tcp/0.0.0.0:7447"]
    ports:
      - "7447:7447"
    restart: unless-stopped

  worker:
    image: graspbo-worker
    build:
      context: ../..
      dockerfile: deploy/docker/worker.Dockerfile
    # The worker id defaults to <container hostname>-<pid>: unique per replica.
    command: ["--connect", "tcp/router:7447", "--lease-ms", "1000"]
    depends_on:
      - router
    deploy:
      replicas: 2
    restart: unless-stopped

  optimizer:
    image: graspbo-optimizer
    command:
      - optimizer
      - --zenoh-config
      - /etc/graspbo/optimizer.json5
      - --connect
      - tcp/router:7447
      - --out
      - /runs
      - --object
      - mug
      - --dims
      - "2"
      - --max-trials
      - "60"
      - --seed
      - "0"
    volumes:
      - runs:/runs
    depends_on:
      - router
      - worker
    restart: "no"

volumes:
  # A named volume starts with the image's /runs, owned by the image's graspbo user.
  runs:
