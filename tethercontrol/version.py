"""The package version, in a module of its own so that the compile cache can key on it without
importing the package's facade."""

PACKAGE_VERSION = "0.3.0"
