// the donor of the precompiled headers (cmake/CargotwinOptions.cmake): an empty program
int main() { return 0; }
