"""The lab report: tables and figures built from results/ and the controllers' own objects."""
