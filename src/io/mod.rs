//! Result files: VTK XML (`.vtu` + `.pvd`), JSON and CSV. Reads nothing of the service.
