"""Pretrained criticality models shipped with cprm (trained by `cprm train-default`)."""
