# The distributed topology: a Dask scheduler, scalable workers, the API and PostgreSQL,
# sharing one volume for the study stores. `docker compose up --scale worker=4`.
services:
  postgres:
    image: postgres:16
    environment:
      POSTGRES_USER: pgt
      POSTGRES_PASSWORD: pgt
      POSTGRES_DB: pgt
    volumes:
      - pgdata:/var/lib/postgresql/data
    healthcheck:
      test: ["CMD", "pg_isready", "-U", "pgt"]
      interval: 5s
      retries: 10

  scheduler:
    build: .
    image: pgt-study
    command: ["dask", "scheduler", "--port", "8786", "--dashboard-address", ":8787"]
    ports:
      - "127.0.0.1:8787:8787"  # the dashboard has no auth: host loopback only (ssh -L to reach it)
    restart: unless-stopped
    healthcheck:
      test: ["CMD", "python", "-c", "import socket; socket.create_connection(('localhost', 8786), 2)"]
      interval: 5s
      retries: 10

  worker:
    image: pgt-study
    command: ["dask", "worker", "tcp://scheduler:8786", "--nworkers", "1", "--nthreads", "1"]
    volumes:
      - studies:/data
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
      PGT_DATABASE_URL: postgresql+psycopg://pgt:pgt@postgres:5432/pgt
      PGT_SCHEDULER: tcp://scheduler:8786
      PGT_API_TOKEN: ${PGT_API_TOKEN:-change-me}
      PGT_LEASE_SECONDS: "20"
    # SIGTERM drains: running studies go back to the queue and resume on the next start
    stop_grace_period: 30s
    restart: unless-stopped
    ports:
      - "8000:8000"
    volumes:
      - studies:/data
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
