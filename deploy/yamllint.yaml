# yamllint settings for deploy/ (yamllint -s -c deploy/yamllint.yaml deploy)
extends: default
rules:
  line-length:
    max: 120
  document-start: disable
  comments:
    min-spaces-from-content: 1
  truthy:
    check-keys: false
