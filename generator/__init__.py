"""crmgen: CRM adaptive output-feedback flight-code generator."""

__version__ = "0.1.0"
