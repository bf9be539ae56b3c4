"""The robots and their sensors as Drake models: the Panda cell, the UVMS, the seabed, the altimeter."""
