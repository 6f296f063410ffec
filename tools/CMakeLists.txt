# C++ tools: the onboard example lives here once the tracker exists.
