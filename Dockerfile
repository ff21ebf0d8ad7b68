# One image for every role: api, scheduler, worker.
FROM python:3.11-slim
WORKDIR /app
COPY pyproject.toml README.md ./
COPY pgtcore pgtcore
COPY worker worker
COPY service service
COPY api api
RUN pip install --no-cache-dir ".[service]" && python -c "import pgtcore; p = pgtcore.Params(); pgtcore.evaluate(p, pgtcore.initial_states(p, [1.05], [0.0]), n_transient=1, n_record=2, parallel=False)"
ENV PGT_DATA_ROOT=/data
EXPOSE 8000
CMD ["python", "-m", "service", "--host", "0.0.0.0", "--port", "8000"]
