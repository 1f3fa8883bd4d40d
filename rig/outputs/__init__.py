"""What the library hands over, rendered: photometric files (formats), exports, conversion,
diagrams, the report as a document (HTML, PDF), and the live view."""
