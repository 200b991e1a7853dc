"""Simulator inputs of ``live``: X-Plane's UDP data output (:mod:`.xplane`), FlightGear's
generic protocol (:mod:`.flightgear`), and what a refused packet looks like (:mod:`.sniff`)."""
