# Grafana dashboard provider: loads deploy/grafana/dashboards/*.json.
# `path` is relative to where Grafana runs; set it to the absolute path of
# deploy/grafana/dashboards in your checkout if Grafana starts elsewhere.
apiVersion: 1
providers:
  - name: toda
    folder: toda
    type: file
    disableDeletion: false
    updateIntervalSeconds: 30
    options:
      path: deploy/grafana/dashboards
