# iasmon on one Docker host: PostgreSQL, Redis (the job queue), a one-shot migration, N API
# replicas behind a small proxy, M job workers, and one volume of traces that they all share.
#
#   cp docker/iasmon.env.example docker/.env      # then replace every example secret in it
#   docker compose -f docker/compose.yaml up -d --build --scale api=2 --scale worker=2
#
# The API answers on http://<host>:8000 (the `proxy` service). See the README, "Deploy".
#
# Secrets and tuning come from docker/.env: Compose reads it for the ${...} below (it lies
# beside this file, in the project directory; variables of the shell take precedence), and
# every IASMON_* line in it also reaches the iasmon containers (env_file). The settings under
# `environment:` fix the topology and take precedence over docker/.env.

name: iasmon

x-iasmon-environment: &iasmon-environment
  IASMON_ENVIRONMENT: production
  IASMON_DATABASE_URL: postgresql+psycopg://iasmon:${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in docker/.env (see docker/iasmon.env.example)}@postgres:5432/iasmon
  IASMON_QUEUE_URL: redis://redis:6379/0
  IASMON_EMBEDDED_WORKER: "false"   # jobs run in the `worker` service only
  IASMON_MIGRATE_ON_START: "false"  # the `migrate` service migrates, once, before the others start
  IASMON_DATA_DIR: /var/lib/iasmon
  IASMON_TRACE_DIR: /var/lib/iasmon/traces  # the `traces` volume, the same in every container
  IASMON_HOST: 0.0.0.0
  IASMON_PORT: "8000"

# One image for the three iasmon services (built from the repository root).
x-iasmon: &iasmon
  image: iasmon:0.1.0
  build:
    context: ..
    dockerfile: docker/Dockerfile
  env_file:
    - path: .env
      required: false  # the secrets are required above; docker/.env may also come from the shell
  environment: *iasmon-environment
  volumes:
    - traces:/var/lib/iasmon/traces
  restart: unless-stopped

services:
  postgres:
    image: postgres:17
    environment:
      POSTGRES_USER: iasmon
      POSTGRES_DB: iasmon
      POSTGRES_PASSWORD: ${POSTGRES_PASSWORD:?set POSTGRES_PASSWORD in docker/.env (see docker/iasmon.env.example)}
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "--username=iasmon", "--dbname=iasmon"]
      interval: 5s
      timeout: 5s
      retries: 12
      start_period: 30s
    restart: unless-stopped

  redis:
    image: redis:7
    # Append-only file: queued job messages survive a restart of Redis (the workers' sweep
    # also enqueues again any queued job whose message was lost).
    command: ["redis-server", "--appendonly", "yes"]
    volumes:
      - redisdata:/data
    healthcheck:
      test: ["CMD", "redis-cli", "ping"]
      interval: 5s
      timeout: 5s
      retries: 12
    restart: unless-stopped

  migrate:
    <<: *iasmon
    command: ["db", "upgrade"]
    restart: "no"
    healthcheck:
      disable: true
    depends_on:
      postgres:
        condition: service_healthy

  api:
    <<: *iasmon
    # Two uvicorn worker processes per replica; `--scale api=N` sets the replicas.
    command: ["serve", "--host", "0.0.0.0", "--port", "8000", "--workers", "2"]
    environment:
      <<: *iasmon-environment
      # uvicorn trusts X-Forwarded-For/-Proto from the proxy (the api port is reachable on
      # the compose network only, not published).
      FORWARDED_ALLOW_IPS: "*"
    deploy:
      replicas: 2
    expose:
      - "8000"
    depends_on:
      migrate:
        condition: service_completed_successfully
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy

  worker:
    <<: *iasmon
    command: ["worker"]
    deploy:
      replicas: 2
    healthcheck:
      disable: true  # no HTTP port; the image's check is the API's /health
    # SIGTERM: the worker stops taking jobs and fails its running ones with the reason.
    stop_grace_period: 30s
    depends_on:
      migrate:
        condition: service_completed_successfully
      postgres:
        condition: service_healthy
      redis:
        condition: service_healthy

  proxy:
    image: caddy:2
    # The one published port: round robin over every `api` replica (docker/Caddyfile).
    ports:
      - "8000:8000"
    volumes:
      - ./Caddyfile:/etc/caddy/Caddyfile:ro
      - caddydata:/data
    depends_on:
      api:
        condition: service_healthy
    restart: unless-stopped

volumes:
  pgdata:
  redisdata:
  traces:
  caddydata:
