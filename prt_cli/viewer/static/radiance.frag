// Nothing is rasterised in the radiance pass (transform feedback only).
void main() {}
