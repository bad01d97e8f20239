# ACT-FLEX on several machines, rehearsed on one: PostgreSQL as the shared store, the API
# (no workers of its own) and N worker containers that know only the database URL.
#
#   export ACTFLEX_DB_PASSWORD=...   # required: there is no default password
#   docker compose up -d db
#   docker compose run --rm api actflex db upgrade
#   docker compose run --rm api actflex keys create admin --role admin   # printed once
#   docker compose up -d --scale worker=3
#
# On real machines run only `db` (or your own PostgreSQL) and `api` here, and on every other
# host: ACTFLEX_DATABASE_URL=postgresql+psycopg://... actflex worker --concurrency N
# (see docs/deployment.md, "Running on several machines").

x-store: &store
  ACTFLEX_DATABASE_URL: postgresql+psycopg://actflex:${ACTFLEX_DB_PASSWORD:?set ACTFLEX_DB_PASSWORD}@db:5432/actflex

services:
  db:
    image: postgres:15
    restart: unless-stopped
    environment:
      POSTGRES_USER: actflex
      POSTGRES_PASSWORD: ${ACTFLEX_DB_PASSWORD:?set ACTFLEX_DB_PASSWORD}
      POSTGRES_DB: actflex
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD-SHELL", "pg_isready -U actflex -d actflex"]
      interval: 2s
      timeout: 3s
      retries: 30

  api:
    build: .
    command: ["actflex", "serve"]  # upgrades the schema, then serves
    environment:
      <<: *store
      ACTFLEX_WORKERS: "0"  # the jobs run in the worker containers
      ACTFLEX_HOST: 0.0.0.0
      ACTFLEX_ALLOWED_HOSTS: ${ACTFLEX_ALLOWED_HOSTS:-[]}
    ports:
      - "8000:8000"
      - "8080:8080"
    restart: unless-stopped
    healthcheck:  # the image's own: /api/health answers 200
      test: ["CMD", "python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/api/health', timeout=2).status != 200)"]
      interval: 15s
      timeout: 3s
      start_period: 30s
      retries: 3
    depends_on:
      db:
        condition: service_healthy

  worker:
    build: .
    command: ["actflex", "worker", "--concurrency", "${ACTFLEX_WORKER_CONCURRENCY:-1}"]
    environment:
      <<: *store
      # Model servers, when modules run on models: reachable from the workers, e.g.
      # ACTFLEX_OLLAMA_BASE_URL: http://gpu-box:11434
    restart: unless-stopped
    healthcheck:  # live while this container's worker beat the store within 30 s
      test: ["CMD", "python", "-c", "import socket, sys; from app.config import Settings; from app.store.db import open_database; from app.store.queries import live_workers; beats, _ = live_workers(open_database(Settings().database_url), 30); sys.exit(not any(b.host == socket.gethostname() for b in beats))"]
      interval: 15s
      timeout: 10s
      start_period: 30s
      retries: 3
    depends_on:
      db:
        condition: service_healthy
    deploy:
      replicas: 2
    stop_grace_period: 30s  # SIGTERM hands a running job back at its next step boundary

volumes:
  pgdata:
