# The distributed topology: a Dask scheduler, scalable workers, the API and PostgreSQL,
# sharing one volume for the study stores. Safe by default, nothing has a default secret:
#
#   export PGT_API_TOKEN=$(python3 -c "import secrets; print(secrets.token_urlsafe(32))")
#   export PGT_DB_PASSWORD=$(python3 -c "import secrets; print(secrets.token_urlsafe(32))")
#   docker compose up --scale worker=4
#
# compose refuses to start without either variable. The API is published on the host's
# loopback only (PGT_PUBLISH=0.0.0.0 publishes it on every interface: put TLS in front of it);
# the scheduler and the workers speak TLS with a certificate the `certs` step makes once into
# its own volume (service/tls.py), and every container runs as the image's user, not root.
services:
  certs:
    build: .
    image: pgt-study
    command: ["python", "-m", "service.tls", "/certs"]
    volumes:
      - certs:/certs
    restart: "no"

  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: pgt
      POSTGRES_PASSWORD: ${PGT_DB_PASSWORD:?set PGT_DB_PASSWORD to the database password (URL-safe characters)}
      POSTGRES_DB: pgt
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "pgt"]
      interval: 5s
      retries: 10

  scheduler:
    image: pgt-study
    command: ["dask", "scheduler", "--protocol", "tls", "--port", "8786", "--dashboard-address", ":8787",
              "--tls-ca-file", "/certs/cluster.pem", "--tls-cert", "/certs/cluster.pem",
              "--tls-key", "/certs/cluster.key"]
    volumes:
      - certs:/certs:ro
    ports:
      - "127.0.0.1:8787:8787"  # the dashboard has no auth: host loopback only (ssh -L to reach it)
    depends_on:
      certs:
        condition: service_completed_successfully
    restart: unless-stopped
    healthcheck:
      test: ["CMD", "python", "-c", "import socket; socket.create_connection(('localhost', 8786), 2)"]
      interval: 5s
      retries: 10

  worker:
    image: pgt-study
    command: ["dask", "worker", "tls://scheduler:8786", "--nworkers", "1", "--nthreads", "1",
              "--tls-ca-file", "/certs/cluster.pem", "--tls-cert", "/certs/cluster.pem",
              "--tls-key", "/certs/cluster.key"]
    volumes:
      - studies:/data
      - certs:/certs:ro
    depends_on:
      scheduler:
        condition: service_healthy
    deploy:
      replicas: 2
    restart: unless-stopped

  api:
    image: pgt-study
    command: ["python", "-m", "service", "--host", "0.0.0.0", "--port", "8000"]
    environment:
      PGT_DATA_ROOT: /data
      PGT_DATABASE_URL: postgresql+psycopg://pgt:${PGT_DB_PASSWORD:?set PGT_DB_PASSWORD}@postgres:5432/pgt
      PGT_SCHEDULER: tls://scheduler:8786
      PGT_TLS_CA_FILE: /certs/cluster.pem
      PGT_TLS_CERT: /certs/cluster.pem
      PGT_TLS_KEY: /certs/cluster.key
      # required: the service also refuses a placeholder or a short token off loopback
      PGT_API_TOKEN: ${PGT_API_TOKEN:?set PGT_API_TOKEN to a secret of 16 characters or more}
      PGT_LEASE_SECONDS: "20"
    # SIGTERM drains: running studies go back to the queue and resume on the next start
    stop_grace_period: 30s
    restart: unless-stopped
    ports:
      - "${PGT_PUBLISH:-127.0.0.1}:8000:8000"
    volumes:
      - studies:/data
      - certs:/certs:ro
    depends_on:
      postgres:
        condition: service_healthy
      scheduler:
        condition: service_healthy
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://localhost:8000/ready')"]
      interval: 10s
      retries: 10

volumes:
  pgdata:
  studies:
  certs:
