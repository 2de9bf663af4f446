# epg on one host: the REST service, the CAN monitor, PostgreSQL, and (profile "dask") a Dask cluster for
# dataset jobs. From the repository root:
#   docker compose -f docker/compose.yaml up -d --build          (or podman-compose -f docker/compose.yaml ...)
#   EPG_DASK_SCHEDULER=tcp://scheduler:8786 docker compose -f docker/compose.yaml --profile dask up -d
# The monitor reads the host's CAN interface (host networking): make it first, e.g. sudo docker/vcan-setup.sh.
name: epg

x-epg-image: &epg-image
  image: ${EPG_IMAGE:-localhost/epg:latest}
  build:
    context: ..
    dockerfile: docker/Dockerfile
    args:
      BASE: ${EPG_BASE_IMAGE:-python:3.11-slim-bookworm}

services:
  service:
    <<: *epg-image
    command: ["serve", "--host", "0.0.0.0", "--port", "8000"]
    ports:
      - "${EPG_PORT:-8000}:8000"
    environment:
      - EPG_DATABASE_URL=postgresql+psycopg://epg:${POSTGRES_PASSWORD:-epg}@db:5432/epg
      - EPG_LOG_FORMAT=${EPG_LOG_FORMAT:-text}
      - EPG_DASK_SCHEDULER  # from the caller's environment, when set (tcp://scheduler:8786 with the dask profile)
    volumes:
      - epg-data:/var/lib/epg
    depends_on:
      db:
        condition: service_healthy
    restart: unless-stopped

  monitor:
    <<: *epg-image
    # the host's network namespace: SocketCAN interfaces belong to it, and the service is its published port
    network_mode: host
    command: ["monitor", "--bus", "${EPG_CAN_BUS:-socketcan:vcan0}", "--service", "http://127.0.0.1:${EPG_PORT:-8000}",
              "--stats", "60"]
    depends_on:
      service:
        condition: service_healthy
    # no HTTP of its own: the image's healthcheck is the service's
    healthcheck:
      disable: true
    restart: unless-stopped

  db:
    image: docker.io/library/postgres:16-bookworm
    environment:
      POSTGRES_USER: epg
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:-epg}
      POSTGRES_DB: epg
    volumes:
      - pg-data:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U epg -d epg"]
      interval: 5s
      timeout: 3s
      retries: 10
    restart: unless-stopped

  scheduler:
    <<: *epg-image
    profiles: ["dask"]
    entrypoint: ["dask", "scheduler"]
    command: ["--port", "8786", "--dashboard-address", ":8787"]
    ports:
      - "8787:8787"  # Dask's dashboard
    healthcheck:
      test: ["CMD", "python3", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8787/health', timeout=4)"]
      interval: 10s
      timeout: 5s
      retries: 5
    restart: unless-stopped

  worker:
    <<: *epg-image
    profiles: ["dask"]
    entrypoint: ["dask", "worker"]
    # one thread per process: the simulator is single-threaded numba code
    command: ["tcp://scheduler:8786", "--nworkers", "${EPG_DASK_WORKERS:-2}", "--nthreads", "1"]
    volumes:
      - epg-data:/var/lib/epg  # the dataset jobs write where the service reads
    depends_on:
      scheduler:
        condition: service_healthy
    healthcheck:
      disable: true
    restart: unless-stopped

volumes:
  epg-data:
  pg-data:
